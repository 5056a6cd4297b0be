"""The browser page: the table, the conversation, drag to demonstrate, push-to-talk (docs/web.md).

`server` serves the page and bridges each tab to a dialogue session; `bus` is its one door to
zenoh; `timeline` turns a demonstration and the questions about it into the page's plot; the
page's own files are in `static/`, shipped with the package.
"""

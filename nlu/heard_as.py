"""What the recognizer hears for the domain's words (heard -> said), learned by
`bench/asr.py --part tuning --dump DUMP` then `bench/asr.py --from-dump DUMP --learn-heard-as`
from the tuning part only (bench.asr.learn_heard_as, at least 2 times by 2 voice families).
Generated: do not edit by hand."""

HEARD_AS = {
    ('along',): (('around',),),
    ('besides',): (('behind',),),
    ('flip',): (('from',),),
    ('line',): (('clockwise',),),
    ('little',): (('tower', 'of'),),
    ('lot',): (('block',),),
    ('mm',): (('around',),),
    ('on',): (('of',),),
    ('to',): (('two',),),
    ('toward',): (('towards',),),
    ('towards',): (('toward',),),
    ('violet',): (('the', 'red'),),
}

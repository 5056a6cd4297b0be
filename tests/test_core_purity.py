"""The learning core stays pure: no adapter library is imported by it."""

from __future__ import annotations

import subprocess
import sys

import pytest


@pytest.mark.parametrize("module", ["agent.core.features", "agent.core.patterns", "agent.core.scoring",
                                    "agent.core.learner", "agent.core.preprocess", "agent.core.implication",
                                    "agent.core.contrast"])
def test_core_purity_imports_no_adapter_library(module):
    code = f"import sys, {module}; print(sorted({{'zenoh', 'pybullet', 'vosk', 'spacy'}} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"

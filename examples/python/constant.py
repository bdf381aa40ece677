#!/usr/bin/env python3
"""A controller that answers every state with the same torque (zero): what the loop
costs a Python controller before any law runs. The bench's Python rows set it beside
smdob.py.

Run it in the loop:  ./launch.sh --controller-cmd "python3 examples/python/constant.py"
"""
import pathlib
import sys

import numpy as np

sys.path.append(str(pathlib.Path(__file__).resolve().parents[2] / "python"))
import hil_client  # noqa: E402


class Constant:
    # q and dq may be views of the library's state (valid until answer returns).
    borrows_state = True

    def __init__(self, scenario):
        self.dof = len(scenario["controller"]["reference"])
        self.answer_ = hil_client.Answer(np.zeros(self.dof))

    def reset(self, dq):
        pass

    def resync(self, dq):
        pass

    def answer(self, t, q, dq):
        return self.answer_


hil_client.main(Constant)

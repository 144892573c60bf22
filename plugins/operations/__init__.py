"""Operation plugins: the calibration procedures of Stages I, II and III.

Each is a contribution of StarAlign's one plugin manifest, ``staralign/plugins/plugin.json``
(read by discovery without running code); its code is imported when it is first used:

==============  =====  ===================================  ==================================
plugin id       stage  factory                              procedure
==============  =====  ===================================  ==================================
stage1-op1      I      ``stage1_ops:op1``                   ``core.procedures.Op1``
stage1-op2a     I      ``stage1_ops:op2a``                  ``core.procedures.Op2a``
stage1-op2b     I      ``stage1_ops:op2b``                  ``core.procedures.Op2b``
stage1-op34     I      ``stage1_ops:op34``                  ``core.procedures.mount_from_two_paths``
stage1          I      ``stage1_ops:stage1``                ops 1, 2a, 2b in sequence, then 3/4
stage2          II     ``stage2_ops:stage2``                ``core.stage2.chains``
stage3          III    ``stage3_ops:stage3``                ``core.flight.estimate_relative``
==============  =====  ===================================  ==================================

The contract (``run(inputs) -> OperationResult``, the stepwise ``plan`` / ``begin`` /
``accept`` interface, result keys and covariance axes, the FrameGraph with provenance) is in
:mod:`.base` and ``README.md`` next to this file. A procedure module that is missing or broken
fails its plugin alone, at load time, with its traceback; discovery never imports it.
"""

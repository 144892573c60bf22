"""Operation-plugin contract and the wrappers around ``staralign.core.procedures``.

An operation factory returns an object with ``run(inputs: Mapping) -> OperationResult`` (the
:class:`staralign.core.pluginapi.Operation` protocol). The built-in ones call the procedure
named by their manifest's ``procedure`` key (``"module:function"``), importing it lazily; the
function is called with ``**inputs`` and its return value is carried in the result (its
``matrices`` / ``covariances`` attributes or keys, if any, are lifted).
"""
from __future__ import annotations

import importlib
import json
from collections.abc import Mapping
from typing import Any

from staralign.core.pluginapi import Manifest, OperationResult, read_manifest_text


class ProcedureOperation:
    def __init__(self, manifest_package: str):
        self.manifest = Manifest.from_dict(json.loads(read_manifest_text(manifest_package)))
        self.target = str(self.manifest.extra.get("procedure", ""))

    def resolve(self):
        mod, _, attr = self.target.partition(":")
        fn: Any = importlib.import_module(mod)
        for part in attr.split("."):
            fn = getattr(fn, part)
        return fn

    def run(self, inputs: Mapping[str, Any]) -> OperationResult:
        result = self.resolve()(**dict(inputs))
        if isinstance(result, OperationResult):
            return result

        def lift(key):
            if isinstance(result, Mapping):
                return result.get(key, {})
            return getattr(result, key, {}) or {}

        return OperationResult(matrices=lift("matrices"), covariances=lift("covariances"),
                               report={"result": result})


def stage1(**settings) -> ProcedureOperation:
    return ProcedureOperation("staralign.plugins.operations.stage1")


def stage2(**settings) -> ProcedureOperation:
    return ProcedureOperation("staralign.plugins.operations.stage2")


def stage3(**settings) -> ProcedureOperation:
    return ProcedureOperation("staralign.plugins.operations.stage3")

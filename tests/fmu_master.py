"""A hostile FMI master for the FMU tests (tests/e2e/test_fmu.py, test_fmu_coop.py): fmpy's
low-level FMU2Slave with berth's own logger callback, so every message an instance logs is kept
by instance name. fmpy's logger proxy is one per process: each Slave installs its own, so the
tests read its messages here, never fmpy's default print (which another test's proxy replaces)."""

from __future__ import annotations

from ctypes import byref
from pathlib import Path

import fmpy
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy

# --------------------------------------------------------------------------------------------
LOG: dict[str, list[str]] = {}  # fmpy's logger proxy is one per process: messages by instance


@fmi2CallbackLoggerTYPE
def _log(env, instance, status, category, message):
    LOG.setdefault(instance.decode(), []).append(message.decode())


class Slave:
    """One instance of an exported FMU (instantiated; ``keep_memory``: the master's freeMemory
    keeps the block, so the instance pointer stays valid after fmi2FreeInstance)."""

    count = 0

    def __init__(self, unzipped: Path, md, keep_memory: bool = False):
        Slave.count += 1
        self.name = f"slave{Slave.count}"
        self.kept: list[int] = []
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = _log
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        self.callbacks.freeMemory = (fmi2CallbackFreeMemoryTYPE(self.kept.append) if keep_memory
                                     else fmi2CallbackFreeMemoryTYPE(fmpy.free))
        addLoggerProxy(byref(self.callbacks))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.outputs = [v.valueReference for v in md.modelVariables
                        if v.causality == "output" and v.type == "Real"]
        self.t0 = float(md.defaultExperiment.startTime)
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipped),
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=self.name)
        self.fmu.instantiate(callbacks=self.callbacks)
        LOG[self.name] = []

    @property
    def messages(self) -> list[str]:
        return LOG[self.name]

    def call(self, function: str, *args) -> int:
        """The status of ``self.fmu.<function>(*args)`` (0: fmi2OK)."""
        try:
            getattr(self.fmu, function)(*args)
        except FMICallException as exc:
            return exc.status
        return 0

    def refused(self, function: str, *args, naming: tuple[str, ...] = ()) -> str:
        """Assert the call returns fmi2Error and logs one new message naming every fragment."""
        before = len(self.messages)
        assert self.call(function, *args) == 3, (function, args)
        new = self.messages[before:]
        assert len(new) == 1, (function, args, new)
        for fragment in naming:
            assert fragment in new[0], (fragment, new[0])
        return new[0]

    def start(self, reals: dict[str, float] | None = None) -> Slave:
        self.fmu.setupExperiment(startTime=self.t0)
        self.fmu.enterInitializationMode()
        if reals:
            self.fmu.setReal([self.vr[n] for n in reals], list(reals.values()))
        self.fmu.exitInitializationMode()
        return self

    def real(self, name: str) -> float:
        return self.fmu.getReal([self.vr[name]])[0]

    def values(self) -> list[float]:
        return self.fmu.getReal(self.outputs)

    def close(self) -> None:
        self.fmu.freeInstance()


def rebuilt_by_fmpy(fmu: Path, tmp_path: Path) -> Path:
    """The FMU with its binaries removed and rebuilt by fmpy from sources/ (its
    buildDescription.xml) with cmake, zipped again (the caller skips without cmake)."""
    import shutil
    import zipfile

    from fmpy import build

    unzipped = tmp_path / "unzipped"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzipped)
    shutil.rmtree(unzipped / "binaries")
    (tmp_path / "build").mkdir()
    build.build_platform_binary(unzipdir=unzipped, build_dir=tmp_path / "build")
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as zf:
        for path in sorted(unzipped.rglob("*")):
            if path.is_file():
                zf.write(path, path.relative_to(unzipped).as_posix())
    return rebuilt

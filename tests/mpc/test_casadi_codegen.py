"""Generated C for the CasADi NMPC (ffsms_drake.mpc.casadi_codegen, issue #28 item 2): the same
numbers as the interpreted graph, compiled once and then loaded from the cache, the missing
compiler noted (auto) or refused (on) in one line."""

from __future__ import annotations

import casadi
import numpy as np
import pytest

from ffsms_drake.mpc import casadi_codegen
from ffsms_drake.mpc.casadi_codegen import compiled
from ffsms_drake.mpc.nmpc import NMPCSettings
from ffsms_drake.mpc.nmpc_casadi import CasadiNMPC

needs_cc = pytest.mark.skipif(casadi_codegen.compiler() is None, reason="no C compiler")


def _fn():
    x = casadi.SX.sym("x", 3)
    y = casadi.sin(x) * x[0] + casadi.exp(x[2])
    return casadi.Function("small", [x], [y, casadi.jacobian(y, x)])


@needs_cc
def test_a_compiled_function_computes_the_same_and_is_cached(tmp_path):
    f = _fn()
    g = compiled(f, "on", tmp_path)
    libs = list(tmp_path.glob("small_*.so"))
    assert len(libs) == 1 and g is not f
    x = [0.3, -1.2, 0.7]
    for a, b in zip(f.call([x]), g.call([x])):
        assert np.abs(np.asarray(a) - np.asarray(b)).max() < 1e-14
        assert a.sparsity() == b.sparsity()
    mtime = libs[0].stat().st_mtime_ns
    compiled(f, "on", tmp_path)  # the same problem: loaded, not compiled again
    assert libs[0].stat().st_mtime_ns == mtime and len(list(tmp_path.glob("*.so"))) == 1
    x2 = casadi.SX.sym("x", 3)  # another problem: another library
    compiled(casadi.Function("small", [x2], [2.0 * x2, casadi.DM.eye(3)]), "on", tmp_path)
    assert len(list(tmp_path.glob("small_*.so"))) == 2


def test_without_a_compiler_auto_notes_once_and_on_refuses(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(casadi_codegen, "compiler", lambda: None)
    monkeypatch.setattr(casadi_codegen, "_NOTED", set())
    f = _fn()
    assert compiled(f, "auto", tmp_path) is f and compiled(f, "auto", tmp_path) is f
    err = capsys.readouterr().err
    assert err.count("no C compiler") == 1 and "codegen auto" in err
    with pytest.raises(ValueError, match=r"^codegen 'on' needs a C compiler"):
        compiled(f, "on", tmp_path)
    assert compiled(f, "off", tmp_path) is f and not list(tmp_path.iterdir())


def test_bad_codegen_settings_name_the_field():
    with pytest.raises(ValueError, match=r"NMPCSettings\.codegen must be one of auto, on, off"):
        NMPCSettings(backend="casadi", codegen="yes")
    with pytest.raises(ValueError, match=r"NMPCSettings\.codegen 'on' is on backend 'casadi' only"):
        NMPCSettings(codegen="on")


@needs_cc
def test_the_compiled_real_time_iteration_gives_the_interpreted_torques(tmp_path):
    from ffsms_drake.model.parameters import FFSMSParameters

    params = FFSMSParameters.nominal()
    x0 = np.concatenate([[0.0], np.radians([45.0, 110.0, 40.0]), np.zeros(3)])
    y = np.tile(np.concatenate([np.radians([45.0, 110.0, 40.0]), np.zeros(3)]), (5, 1))
    y[1:, :3] += 1e-3
    sols = {}
    for cg in ("off", "on"):
        ocp = CasadiNMPC(params, "joint", NMPCSettings(backend="casadi", solver="sqp_rti", codegen=cg,
                                                       codegen_dir=str(tmp_path)))
        first = ocp.solve(x0, y, np.zeros(3))
        sols[cg] = ocp.solve(x0, y, np.zeros(3), warm_start=first)  # the warm-started QP too
        assert first.success and sols[cg].success
    assert np.abs(sols["off"].u).max() > 1.0
    assert np.abs(sols["on"].u - sols["off"].u).max() < 1e-9 * np.abs(sols["off"].u).max()
    assert len(list(tmp_path.glob("qp_data_*.so"))) == 1

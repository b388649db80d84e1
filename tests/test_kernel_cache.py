"""The compile notice and ``pinbal warmup`` (pinbal.model.kernel_cache): which kernels a command needs, read from
numba's cache index without compiling; the notice before a compilation and none after; every
signature the commands' solves call listed; and, slow, a fresh cache: the first box solve, then
contact, predicted, and nothing after warmup."""
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pinocchio as pin
import pytest
from numba.core.caching import IndexDataCacheFile

from pinbal.model import kernel_cache as kernels
from pinbal.model.body import load_body
from pinbal.settings import BUILT_IN_BODIES


def box_entries():
    return kernels.needed([load_body("two_link")], ("ddp",), "box")


def write_index(folder, entry, stamp=None, data=True):
    """numba's index of the entry's kernel in ``folder``, holding its signature (as numba writes it), and
    the data file unless not ``data``."""
    kernel = entry.kernel
    impl = kernel._cache._impl
    index = IndexDataCacheFile(str(folder), impl.filename_base, stamp or impl.locator.get_source_stamp())
    name = f"{impl.filename_base}.{len(index._load_index()) + 1}.nbc"
    key = kernel._cache._index_key(tuple(entry.signature), kernel.targetctx.codegen())
    index._save_index({**index._load_index(), key: name})
    if data:
        (folder / name).write_bytes(b"")


def test_an_empty_cache_lacks_every_kernel_and_an_index_entry_holds_one(tmp_path):
    entries = box_entries()
    assert kernels.missing(entries, str(tmp_path)) == entries
    write_index(tmp_path, entries[0])
    assert kernels.missing(entries, str(tmp_path)) == entries[1:]
    write_index(tmp_path, entries[1], data=False)  # an index entry whose data file is gone
    assert kernels.missing(entries, str(tmp_path)) == entries[1:]


def test_an_index_of_another_source_holds_nothing(tmp_path):
    """numba ignores an index written from another version of the module's source: so does the notice."""
    entry = box_entries()[0]
    write_index(tmp_path, entry, stamp=b"another source")
    assert kernels.missing([entry], str(tmp_path)) == [entry]


def test_another_signature_of_the_kernel_is_not_the_one_needed(tmp_path):
    entry = box_entries()[0]  # the closed-loop rollout on a planar chain
    spatial = [e for e in kernels.every_entry() if (e.name, e.kind) == (entry.name, 6)]
    write_index(tmp_path, spatial[0])
    assert kernels.missing([entry, *spatial], str(tmp_path)) == [entry]


def test_the_kernels_do_not_depend_on_the_number_of_joints():
    signatures = {name: {(e.name, e.signature) for e in kernels.needed([load_body(name)], ("ddp",), "contact")}
                  for name in BUILT_IN_BODIES}
    assert len({frozenset(s) for s in signatures.values()}) == 1
    assert {e.kind for e in kernels.needed([load_body("four_link")], ("ddp",), "box")} == {3, 0}


def test_a_chain_off_the_sagittal_plane_is_the_other_specialisation():
    """A placement rotated about x: the chain's arrays keep all six spatial components (kind 6), the
    chain-free kernels are the same, and every_entry holds both kinds."""
    model = pin.Model()
    index = model.addJoint(0, pin.JointModelRY(), pin.SE3(pin.rpy.rpyToMatrix(0.3, 0.0, 0.0), np.zeros(3)), "ankle")
    model.appendBodyToJoint(index, pin.Inertia.FromCylinder(70.0, 0.05, 2.0), pin.SE3.Identity())
    chain, contact = kernels.chain_types(model)
    spatial = kernels.entries_of(chain, contact)
    assert {e.kind for e in spatial} == {6}
    assert {(e.name, e.signature) for e in spatial} <= {(e.name, e.signature) for e in kernels.every_entry()}
    planar = kernels.entries_of(*kernels.chain_types(load_body("one_link").model))
    assert [e.name for e in spatial] == [e.name for e in planar] and {e.kind for e in planar} == {3}


def test_the_lqr_needs_no_solver_kernels_and_the_box_no_contact_ones():
    body = [load_body("one_link")]
    assert {e.group for e in kernels.needed(body, ("lqr",), "box")} == {"dynamics", "derivatives"}
    assert {e.group for e in kernels.needed(body, ("ddp",), "box")} == {"dynamics", "derivatives", "box-DDP"}
    contact = kernels.needed(body, ("lqr",), "contact")
    assert {e.group for e in contact} == {"dynamics", "derivatives", "contact"}
    assert "constrained_rollout" not in {e.name for e in contact}  # the LQR's closed loop is not compiled


def test_the_notice_names_what_compiles_and_how_long():
    entries = box_entries()
    assert kernels.notice([]) is None
    line = kernels.notice(entries)
    assert line.startswith("pinbal: compiling its numba kernels for the dynamics, dynamics derivatives and "
                           "box-DDP solver (planar chains)")
    assert "contact" not in line
    idle, busy = kernels.estimate(entries)
    assert 20 < idle < busy and kernels._span(idle) in line and kernels._span(busy) in line
    contact = [e for e in kernels.needed([load_body("two_link")], ("ddp",), "contact") if e.group == "contact"]
    line = kernels.notice(contact)
    assert "kernels for the contact support (planar chains)" in line
    assert "dynamics" not in line and "box-DDP" not in line


def test_the_estimate_counts_a_group_once_per_chain_kind():
    entries = kernels.every_entry()
    idle, _ = kernels.estimate(entries)
    assert idle == sum(kernels.SECONDS.values())
    assert kernels.estimate(entries[:1] * 3) == kernels.estimate(entries[:1])


@pytest.mark.parametrize("missing", [False, True])
@pytest.mark.parametrize("quiet", [False, True])
def test_the_command_prints_the_notice_before_a_compilation_unless_quiet(monkeypatch, missing, quiet):
    from click.testing import CliRunner

    import pinbal.cli

    monkeypatch.setattr(kernels, "missing", lambda entries: list(entries) if missing else [])
    arguments = ["lqr", "--body", "one_link", "--push", "1", "--horizon", "0.5"] + (["--quiet"] if quiet else [])
    result = CliRunner().invoke(pinbal.cli.cli, arguments)
    assert result.exit_code == 0, result.output
    assert ("pinbal: compiling its numba kernels for the dynamics" in result.stderr) is (missing and not quiet)


WORKLOADS = textwrap.dedent("""
    import json, sys
    import numpy as np
    from numba.core.registry import CPUDispatcher
    from pinbal.model import kernel_cache as kernels
    from pinbal.model.body import load_body
    from pinbal.study.one_push import run_push
    from pinbal.settings import BalanceSettings
    from pinbal.solvers.qp import project, solve_box_qp_proxsuite

    body = load_body("two_link")
    for support in ("box", "contact"):
        for entry in kernels.needed([body], ("ddp", "lqr"), support):
            entry.kernel.compile(tuple(entry.signature))  # loaded from numba's cache, or compiled
    dispatchers = {f"{name}.{key}": value for name, module in list(sys.modules.items()) if name.startswith("pinbal")
                   for key, value in vars(module).items()
                   if isinstance(value, CPUDispatcher) and value.py_func.__module__ == name}
    before = {name: len(d.overloads) for name, d in dispatchers.items()}
    for support in ("box", "contact"):
        settings = BalanceSettings(horizon=1.0, support=support)
        for controller in ("ddp", "lqr"):
            run_push(body, 20.0, controller, settings, jobs=2 if controller == "ddp" else 1)
    solve_box_qp_proxsuite(np.eye(2), np.array([5.0, -5.0]), -np.ones(2), np.ones(2))  # the proxsuite knots' polish
    project(np.array([2.0, 0.0]), -np.ones(2), np.ones(2), np.array([[1.0, 1.0]]), np.array([0.5]))
    print(json.dumps(sorted(name for name, d in dispatchers.items() if len(d.overloads) > before[name])))
""")


def test_every_kernel_the_commands_call_is_an_entry():
    """With ``needed``'s entries compiled (or loaded), solves and LQR runs on both supports, on one and
    two processes, and the QPs' rarer paths call no kernel with another signature: none compiles more.
    (A kernel called from Python that ``pinbal.model.kernel_cache`` does not list would compile here.)"""
    result = subprocess.run([sys.executable, "-c", WORKLOADS], capture_output=True, text=True, timeout=1800)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout.splitlines()[-1]) == []


def snapshot(folder):
    return {(path, os.stat(os.path.join(path, name)).st_mtime_ns, name)
            for path, _, names in os.walk(folder) for name in names}


@pytest.mark.slow
def test_a_fresh_cache_the_notice_predicts_and_after_warmup_nothing_compiles(tmp_path):
    """NUMBA_CACHE_DIR empty: the first box solve names the box kernels, the first contact one only the
    contact kernels, a second run nothing; warmup compiles the rest, a second warmup nothing, and
    after it a four-link contact solve and a humanoid's LQR compile nothing (the cache stays as it is)."""
    environment = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}

    def pinbal(*arguments):
        result = subprocess.run([sys.executable, "-m", "pinbal.cli", *arguments], env=environment,
                                capture_output=True, text=True, timeout=3600)
        assert result.returncode == 0, result.stderr
        return result

    def notice(result):
        return [line for line in result.stderr.splitlines() if line.startswith("pinbal: compiling")]

    small = ("--body", "one_link", "--push", "2.5", "--horizon", "0.5")
    [line] = notice(pinbal("solve", *small))
    assert "for the dynamics, dynamics derivatives and box-DDP solver (planar chains)" in line
    [line] = notice(pinbal("solve", *small, "--support", "contact"))
    assert "for the contact support (planar chains)" in line and "dynamics" not in line
    assert notice(pinbal("solve", *small, "--support", "contact")) == []
    first = pinbal("warmup").stdout
    assert "compiled dynamics for non-planar chains" in first and "for planar chains" not in first
    assert "nothing to compile" in pinbal("warmup").stdout
    before = snapshot(tmp_path / "cache")
    assert notice(pinbal("solve", "--body", "four_link", "--push", "5", "--horizon", "0.5", "--support", "contact")) == []
    from pinbal.model.sagittal import robot_names

    if "human" in robot_names():
        assert notice(pinbal("lqr", "--body", "human", "--push", "5", "--horizon", "0.5", "--support", "contact")) == []
    assert snapshot(tmp_path / "cache") == before

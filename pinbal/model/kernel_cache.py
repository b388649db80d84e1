"""pinbal's compiled kernels (numba, ``cache=True``): the ones a command calls, whether numba's on-disk
cache holds them, and their compilation ahead of time (``pinbal warmup``).

numba compiles a kernel once per signature, the numba types of its arguments, and keeps the machine
code on disk, next to the modules (``__pycache__``) or in NUMBA_CACHE_DIR: one index file per kernel
(``*.nbi``) maps each signature (with the CPU and the function's bytecode) to a data file, and numba
ignores an index written from another version of the module's source. A kernel that Python calls
carries the kernels it calls compiled into it (numba caches those apart too), so a command needs the
signatures of the kernels Python calls: ``needed`` lists them (``Entry``), and ``missing`` reads the
index of each as numba does, compiling nothing. The notice (``announcement``) counts the ones every
such run calls; a few small ones that only some runs call (a QP's rarer path) compile in a second or
two when they do, unannounced.

A signature depends on the chain's kind, never on its number of joints (numba types an array by its
dtype, dimensions and layout, not its size). The chain's arrays carry its plane
(``pinbal.model.compiled_chain._plane``): three spatial components for a planar chain (the built-in bodies,
and a URDF whose joints, placements and inertias all keep to the sagittal plane) and six for the
others (the example-robot-data humanoids' reductions): two specialisations of every kernel that takes
the chain. The box-DDP kernels do not take it. ``pinbal warmup`` compiles every entry for both.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Callable, Iterable

import numpy as np
from numba import typeof, types
from numba.core.caching import IndexDataCacheFile

from pinbal.model.body import Body, load_body
from pinbal.settings import BUILT_IN_BODIES

V, M, T = (types.Array(types.float64, dims, "C") for dims in (1, 2, 3))  # C-contiguous float arrays
SHARED_T = types.Array(types.float64, 3, "A", readonly=True)  # np.broadcast_to: the batches' terminal Hessian
INTEGERS, FLAGS = types.Array(types.int64, 1, "C"), types.Array(types.boolean, 1, "C")
F, N, B = types.float64, types.int64, types.boolean
BOX_WORK = types.Tuple((INTEGERS, M, M))  # pinbal.solvers.qp.box_workspace

GROUPS = {  # name (pinbal warmup's): what the notice calls its kernels' work
    "dynamics": "dynamics",  # the closed-loop rollout on the compiled ABA
    "derivatives": "dynamics derivatives",  # the step Jacobians
    "box-DDP": "box-DDP solver",  # its backward pass and box QP, the bounds' terms
    "contact": "contact support",  # its rows, the projected rollout, the general QP
}
KINDS = {3: "planar chains", 6: "non-planar chains, as the humanoids'", 0: "any chain"}  # by the chain's plane
# Compile time of each group and chain kind, s (numba compiles on one core): the CPU time of each in
# ``pinbal warmup`` from an empty cache on an idle 2-core AMD EPYC virtual machine (3.4 CPU-minutes in all;
# the wall time the same); on 2 cores shared with other work (load average 3-7) a first run took up to BUSY
# times that (bench/first_run.sh measures both).
SECONDS = {("dynamics", 3): 11.0, ("derivatives", 3): 16.0, ("contact", 3): 70.0, ("dynamics", 6): 12.0,
           ("derivatives", 6): 18.0, ("contact", 6): 60.0, ("box-DDP", 0): 11.0, ("contact", 0): 7.0}
BUSY = 2.5


@dataclass(frozen=True)
class Entry:
    """A kernel that Python calls, and one signature: ``group`` (``GROUPS``), ``kind`` (``KINDS``: 3 or
    6, the chain's plane, or 0 for a kernel without the chain), the controllers and supports of the
    commands that call it, and whether each of their runs does (``always``; else only some: a QP's
    rarer path)."""

    group: str
    module: str
    name: str
    signature: tuple
    kind: int
    controllers: frozenset = frozenset({"ddp", "lqr"})
    supports: frozenset = frozenset({"box", "contact"})
    always: bool = True

    @property
    def kernel(self):
        """The numba dispatcher."""
        import importlib

        return getattr(importlib.import_module(self.module), self.name)

    def __str__(self) -> str:
        return f"{self.module.rsplit('.', 1)[-1]}.{self.name}"


DDP, BOX, CONTACT = frozenset({"ddp"}), frozenset({"box"}), frozenset({"contact"})


def entries_of(chain_type, contact_type) -> list[Entry]:
    """The entries of one chain type (``typeof`` of ``pinbal.model.compiled_chain``'s arrays) and its contact
    arrays' (of ``pinbal.model.compiled_contact``; None: no compiled contact rows); the chain-free ones with
    kind 0. Each signature is the one the calling code's arrays have (tests/test_kernel_cache.py runs the
    commands' solves and finds no other)."""
    from pinbal.model.compiled_chain import ClosedLoop

    kind = chain_type.types[7].count if chain_type is not None else 0
    chained, contact = "pinbal.model.compiled_chain", "pinbal.model.compiled_contact"
    plan = types.NamedTuple((V, M, T, M, M, V, V), ClosedLoop)  # x0, u_ff, K, xs_ref, offsets, lower, upper
    entries = [] if chain_type is None else [
        Entry("dynamics", chained, "closed_loop_rollout", (chain_type, F, plan, M, M), kind),
        Entry("derivatives", "pinbal.model.compiled_derivatives", "aba_derivatives", (chain_type, M, M, T, T, T), kind),
        Entry("derivatives", "pinbal.model.compiled_derivatives", "step_jacobians", (chain_type, F, M, M, T, T), kind),
    ]
    if contact_type is not None:
        entries += [
            Entry("contact", contact, "contact_rows", (contact_type, M, M, T, M, T), kind, supports=CONTACT),
            Entry("contact", contact, "constraint_rows", (contact_type, V, M, V), kind, supports=CONTACT),
            Entry("contact", contact, "constrained_rollout", (contact_type, F, plan, M, M, N, B), kind,
                  DDP, CONTACT),
        ]
    return entries


def chain_free_entries() -> list[Entry]:
    """The entries whose signatures hold no chain (kind 0): box-DDP's and the general QP's."""
    ddp, qp, al = "pinbal.solvers.boxddp", "pinbal.solvers.qp", "pinbal.solvers.augmented_lagrangian"
    expansion = types.Tuple((T, T, M, M, T, T, T, M))  # fx, fu, lx, lu, lxx, luu, lux, gaps
    policy = types.Tuple((M, T, M, T, V))  # k, K, Vx, Vxx, dv
    q = types.Tuple((V, V, M, M, M))  # qx, qu, qxx, quu, qux
    pair = types.UniTuple(M, 2)  # the box's (lower, upper)
    backward = (N, B, FLAGS, expansion, pair, F, policy, M, V)
    general = (N, expansion, pair, types.Tuple((T, M)), F, policy, M, q)
    return [
        Entry("box-DDP", ddp, "_backward_knots", backward, 0, DDP, BOX),
        Entry("box-DDP", qp, "kkt_point", (M, V, INTEGERS, V, V, V, V, BOX_WORK), 0, DDP, BOX, always=False),
        Entry("box-DDP", qp, "box_workspace", (N,), 0, DDP, BOX, always=False),
        Entry("box-DDP", "pinbal.control.problem", "_bounds", (V, V, T, T), 0, DDP),
        Entry("box-DDP", al, "_shifted_terms", (T, T, V, T, T), 0, DDP),
        *(Entry("box-DDP", ddp, "_all_finite", (array,), 0, DDP) for array in (V, M, T)),
        Entry("box-DDP", ddp, "_all_finite", (SHARED_T,), 0, DDP, always=False),  # batches only
        Entry("contact", ddp, "_general_knots", general, 0, DDP, CONTACT),
        Entry("contact", ddp, "_value_update", (q, policy, N, V, M), 0, DDP, CONTACT, always=False),
        Entry("contact", qp, "candidate_sets", (V, N), 0, supports=CONTACT, always=False),
        Entry("contact", qp, "kkt_of_row_sets", (M, V, M, V, V, V), 0, supports=CONTACT, always=False),
    ]


def chain_types(model) -> tuple:
    """(chain type, contact arrays' type) of a body's kernels (its Pinocchio model's), each None where
    they do not apply (no revolute tree; more than one joint on the foot): the types of the arrays
    themselves, built without the checks against Pinocchio (which run the kernels)."""
    from pinbal.model.compiled_chain import chain_arrays
    from pinbal.model.compiled_contact import complex_chain, on_one_joint

    chain = chain_arrays(model)
    if chain is None:
        return None, None
    contact = (chain, complex_chain(chain), np.zeros((1, 3)), np.zeros(1)) if on_one_joint(chain) else None
    return typeof(chain), None if contact is None else typeof(contact)


def needed(bodies: Iterable[Body], controllers: Iterable[str], support: str) -> list[Entry]:
    """The entries that commands on these bodies with these controllers ("ddp", "lqr") and support
    call, each once."""
    controllers, found = set(controllers), {}
    for body in bodies:
        for entry in entries_of(*chain_types(body.model)) + chain_free_entries():
            if entry.controllers & controllers and support in entry.supports:
                found.setdefault((entry.module, entry.name, entry.signature), entry)
    return list(found.values())


def every_entry() -> list[Entry]:
    """Every entry any command can call: both chain kinds (``KINDS``), both supports, both controllers."""
    chain, contact = chain_types(load_body(BUILT_IN_BODIES[0]).model)
    spatial = types.Tuple((*chain.types[:7], types.UniTuple(types.int64, 6)))
    spatial_contact = types.Tuple((spatial, types.Tuple((*contact.types[1].types[:7], spatial.types[7])),
                                   *contact.types[2:]))
    return entries_of(chain, contact) + entries_of(spatial, spatial_contact) + chain_free_entries()


def _index(kernel, folder: str | None = None) -> tuple[IndexDataCacheFile, dict] | None:
    """numba's index file of the kernel (in ``folder`` instead of numba's cache folder of its module, if
    given) and its entries, {key: data file}: empty where absent, written by another numba or from
    another source of the module (as numba reads it); None where the kernel is not cached on disk."""
    cache = getattr(kernel, "_cache", None)
    impl = getattr(cache, "_impl", None)
    if impl is None:  # numba's NullCache: caching off
        return None
    index = IndexDataCacheFile(folder or cache.cache_path, impl.filename_base, impl.locator.get_source_stamp())
    return index, index._load_index()


def cached(entry: Entry, folder: str | None = None) -> bool:
    """Whether numba's cache holds the entry's signature (with its data file), as numba looks it up: by
    the signature, the CPU and the bytecode's hash; or, numba's own cache folder looked at, whether
    this process has it compiled already."""
    kernel = entry.kernel
    if folder is None and tuple(entry.signature) in kernel.overloads:
        return True
    found = _index(kernel, folder)
    if found is None:
        return False
    index, overloads = found
    name = overloads.get(kernel._cache._index_key(tuple(entry.signature), kernel.targetctx.codegen()))
    return name is not None and os.path.exists(os.path.join(index._cache_path, name))


def missing(entries: Iterable[Entry], folder: str | None = None) -> list[Entry]:
    """The entries that would compile (``cached``: not in numba's cache)."""
    return [entry for entry in entries if not cached(entry, folder)]


def _span(seconds: float) -> str:
    """'40 s', '2 min', '1.5 min'."""
    if seconds < 90:
        return f"{max(5, 5 * round(seconds / 5)):.0f} s"
    return f"{round(seconds / 30) / 2:g} min"


def estimate(entries: Iterable[Entry]) -> tuple[float, float]:
    """Seconds the entries take to compile on 2 idle cores and on busy ones (``SECONDS``, ``BUSY``):
    the time of each group and chain kind they are in, once."""
    idle = sum(SECONDS[key] for key in {(e.group, e.kind) for e in entries})
    return idle, BUSY * idle


def announcement(bodies: Iterable[Body], controllers: Iterable[str], support: str) -> str | None:
    """``notice`` of the kernels that every run of these commands calls (``needed``, ``Entry.always``)
    and numba's cache lacks; None when it holds them all."""
    return notice(missing([entry for entry in needed(bodies, controllers, support) if entry.always]))


def notice(entries: list[Entry]) -> str | None:
    """The line that says what compiles and how long it takes, or None when nothing does."""
    if not entries:
        return None
    kinds = sorted({entry.kind for entry in entries if entry.kind})
    labels = [label for group, label in GROUPS.items() if any(entry.group == group for entry in entries)]
    idle, busy = estimate(entries)
    what = ", ".join(labels[:-1]) + " and " + labels[-1] if len(labels) > 1 else labels[0]
    where = f" ({' and '.join(KINDS[kind] for kind in kinds)})" if kinds else ""
    return (f"pinbal: compiling its numba kernels for the {what}{where}, once: cached on disk; about "
            f"{_span(idle)} on 2 idle cores, {_span(busy)} on busy ones (pinbal warmup compiles them all ahead)")


def warm(entries: list[Entry], progress: Callable | None = None) -> list[tuple[Entry, float, float]]:
    """Compile the entries that are not cached, by group (``progress(group, kind, count)`` gives a
    context, a tqdm bar, told each kernel's name, ``set_postfix_str``, and its end, ``update``):
    [(entry, seconds, process seconds)] of each."""
    done = []
    todo = missing(entries)
    for key in dict.fromkeys((entry.group, entry.kind) for entry in todo):
        group = [entry for entry in todo if (entry.group, entry.kind) == key]
        with (progress(*key, len(group)) if progress else _Silent()) as bar:
            for entry in group:
                bar.set_postfix_str(entry.name)
                wall, cpu = time.perf_counter(), time.process_time()
                entry.kernel.compile(tuple(entry.signature))
                done.append((entry, time.perf_counter() - wall, time.process_time() - cpu))
                bar.update()
    return done


class _Silent:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n: int = 1):
        pass

    def set_postfix_str(self, text: str):
        pass

"""A law's and a plant's kernel called through its address (hybridctl/address_calls.py):
``command`` compiles once for every law and holds none of a law's code, a kernel's exception
reaches the caller, a kernel of the wrong result type is refused by name, and the calls leak
no memory."""

from __future__ import annotations

import dataclasses
import gc
from typing import Any, NamedTuple

import numpy as np
import pytest
from numba import njit
from numba.core.runtime import _nrt_python, rtsys

from hybridctl import simulate
from hybridctl.controllers.base import CompiledController
from hybridctl.hooks import compiled_law
from hybridctl.scenarios import get_scenario
from hybridctl.simulation import compiled_step
from hybridctl.simulation.options import SimulationOptions


class RaisingLaw(NamedTuple):
    t_raise: float  # [s]


@compiled_law(RaisingLaw)
@njit
def raising_command(law: RaisingLaw, memory: Any, inputs: Any) -> Any:
    """Gravity compensation, which raises from t_raise on."""
    if inputs.t >= law.t_raise:
        raise ValueError("the law gave up")
    tau = inputs.model.bias.copy()
    return tau, np.zeros((tau.shape[0], inputs.lam.shape[0])), True


class StridedLaw(NamedTuple):
    gain: float


@compiled_law(StridedLaw)
@njit
def strided_command(law: StridedLaw, memory: Any, inputs: Any) -> Any:
    """Returns τ₀ as a strided view: not the C-contiguous array the step reads."""
    both = np.zeros(2 * inputs.v.shape[0])
    return both[::2], np.zeros((inputs.v.shape[0], inputs.lam.shape[0])), True


class _OwnController(CompiledController):
    name = "own"

    def __init__(self, constraint: Any, reference: Any, record: Any) -> None:
        self.constraint, self.reference, self._record = constraint, reference, record

    def law_record(self) -> Any:
        return self._record


def _run(record: Any = None, controller: str | None = None, t_end: float = 0.02) -> Any:
    scenario = get_scenario("paper", t_end=t_end, controller=controller)
    if record is not None:
        base = scenario.controller
        own = _OwnController(base.constraint, base.reference, record)
        scenario = dataclasses.replace(scenario, controller=own)
    return simulate(
        scenario.plant,
        scenario.controller,
        scenario.q0,
        scenario.v0,
        t_end=scenario.t_end,
        dt=scenario.dt,
        progress=False,
        options=SimulationOptions(stepper="compiled"),
    )


def test_command_compiles_once_for_every_law_and_holds_none_of_their_code():
    for law in ("fnn-smc", "computed-torque"):
        _run(controller=law)
    (signature,) = compiled_step.command.signatures
    assert len(compiled_step.law_entry.signatures) >= 2
    fresh = njit(compiled_step.command.py_func)  # a cached function's code cannot be read
    fresh.compile(signature)
    code = fresh.overloads[signature].library.get_llvm_str()
    assert "law_entry" not in code and "LLVMPY" not in code
    for kernel in ("sliding_mode_command", "computed_torque_command", "learned_output"):
        assert kernel not in code  # called through its address, not linked in


def test_a_kernel_s_exception_reaches_the_caller():
    with pytest.raises(ValueError, match="the law gave up"):
        _run(RaisingLaw(t_raise=0.01))


def test_a_kernel_that_returns_another_type_is_refused_by_name_before_the_first_step():
    with pytest.raises(TypeError, match=r"strided_command returns .*array\(float64, 1d, A\)"):
        _run(StridedLaw(1.0))


@pytest.fixture
def allocation_counts():
    _nrt_python.memsys_enable_stats()
    yield rtsys.get_allocation_stats
    _nrt_python.memsys_disable_stats()


def test_the_calls_through_addresses_leak_nothing(allocation_counts):
    _run(RaisingLaw(t_raise=1.0))  # compiled, and its first allocations made
    gc.collect()
    before = allocation_counts()
    _run(RaisingLaw(t_raise=1.0), t_end=0.05)
    gc.collect()
    after = allocation_counts()
    assert after.alloc - before.alloc > 500  # every step allocates its temporaries
    assert after.alloc - after.free <= before.alloc - before.free  # none of them is left
    assert after.mi_alloc - after.mi_free <= before.mi_alloc - before.mi_free


def test_an_address_never_linked_raises_instead_of_calling_it():
    from hybridctl.controllers.base import NO_MEMORY
    from hybridctl.hooks import call_law
    from hybridctl.references import ReferenceTable
    from hybridctl.step_inputs import LawInputs, empty_model_terms

    row = np.zeros(2)
    terms = empty_model_terms(nv=2)
    inputs = LawInputs(0.0, row, row, np.zeros(1), terms, ReferenceTable(*(row,) * 9))

    @njit
    def unlinked(law: Any, memory: Any, inputs: Any) -> Any:
        return call_law(0, law, memory, inputs)

    with pytest.raises(RuntimeError, match="called a law before its address was linked"):
        unlinked(RaisingLaw(1.0), NO_MEMORY, inputs)


class UnlinkedDynamics(NamedTuple):
    stiffness: float


def test_a_plant_record_without_a_kernel_is_refused_naming_the_decorator():
    record = UnlinkedDynamics(1.0)
    with pytest.raises(KeyError, match=r"@compiled_response\(UnlinkedDynamics\)"):
        compiled_step.plant_form(record, record, record)

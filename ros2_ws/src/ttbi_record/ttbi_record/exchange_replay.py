"""A recorded lockstep exchange against the in-process run, step by step: where do they part?

    python -m ttbi_record.exchange_replay BAG [--scenario S]

For debugging the STM over the twin (the RSSI bridge paper, section 3.1; docs/design.md, "The
STM contract"). The bag of a twin run with ``--record-exchange`` holds every request the
coordinator sent to the vehicle and track-bridge nodes and every reply (ttbi_record.exchange).
This runs the same scenario in this process, on the coordinator's step path (step_paths.
STEP_SPLIT, which tests/test_compiled_step.py holds to the compiled step bit for bit) with
this process's models, and notes what the STM loop asks of each model and what it answers
(:class:`ModelTap`). Both sides become one list of events per node, in the order a node
handles them (VehicleStep.srv, TrackBridgeStep.srv):

- ``static loads`` / ``static response``, ``set static``: the static start;
- ``commit`` of step n (a prediction request of step n + 1 carries it, or a MODE_COMMIT request);
- ``sample`` at t: the committed state's sensor readings (the reply that carries them);
- ``predict`` of step n: the predicted forces (or interface loads) and the tentative response.

It then compares the two lists event by event, every number exactly (the twin's histories
equal the in-process runner's bit for bit, tests/test_lockstep.py), and reports the first
event that differs: the node, the step, the field, how many values differ and the largest
difference with the recorded and the in-process value. Exit codes: 0 every event equal, 1 a
difference (reported), 2 bad input (a bag without an exchange, a scenario that is not the
bag's: its SHA-256 is in the bag's metadata).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

import numpy as np
from ttbi_common.scenario import ScenarioError, load_scenario_file, scenario_hash
from ttbi_contact.runner.in_process import run_simulation
from ttbi_contact.runner.simulation import build_simulation, resolve_scenario
from ttbi_contact.solver.step_paths import STEP_SPLIT
from ttbi_io.bag_reader import BagReadError, open_bag

from .exchange import read_exchange

# The mode constants of VehicleStep.srv and TrackBridgeStep.srv (tests/test_exchange.py checks them).
MODE_PREDICT, MODE_COMMIT, MODE_STATIC, MODE_SET_STATIC = 0, 1, 2, 3


@dataclass
class Event:
    """One thing a node does: its kind, the step (or None), the time of a sample, its numbers."""

    kind: str
    step: int | None
    t_s: float | None
    values: dict            # field name -> numpy array or float


class ModelTap:
    """A model of this process (VehicleModel or TrackBridgeModel) that notes, as Events, what
    the STM loop asks of it and what it answers; everything else goes to the model."""

    def __init__(self, model, node: str):
        self._model = model
        self.node = node
        self.events = []

    def __getattr__(self, name):
        return getattr(self._model, name)

    def _note(self, kind, step=None, t_s=None, **values):
        self.events.append(Event(kind, step, t_s, {k: _numbers(v) for k, v in values.items()}))

    def commit(self, step, dt, *loads):
        self._model.commit(step, dt, *loads)
        self._note("commit", step, dt_s=dt, **self._loads(loads))

    def _loads(self, loads) -> dict:
        if self.node == "vehicle":
            return {"wheel_forces_n": loads[0]}
        return {"interface_dofs": loads[0], "interface_loads_n": loads[1]}


class VehicleTap(ModelTap):
    def static_wheel_loads_N(self, wheel_disp_m=None):
        forces = self._model.static_wheel_loads_N(wheel_disp_m)
        self._note("static loads", wheel_disp_m=[] if wheel_disp_m is None else wheel_disp_m,
                   reply_wheel_forces_n=forces)
        return forces

    def set_static_state(self, wheel_disp_m, wheel_disp_next_m=None, delta_t=None):
        forces = self._model.set_static_state(wheel_disp_m, wheel_disp_next_m, delta_t)
        self._note("set static", wheel_disp_m=wheel_disp_m,
                   wheel_disp_next_m=[] if wheel_disp_next_m is None else wheel_disp_next_m,
                   delta_t_s=0.0 if delta_t is None else delta_t, reply_wheel_forces_n=forces)
        return forces

    def predict(self, step, dt, wheel_forces_N):
        disp = self._model.predict(step, dt, wheel_forces_N)
        self._note("predict", step, dt_s=dt, wheel_forces_n=wheel_forces_N, reply_wheel_disp_m=disp)
        return disp

    def body_accelerations_mps2(self, t_s=None):
        body = self._model.body_accelerations_mps2(t_s)
        self._note("sample", None, t_s, reply_body_acc_mps2=body)
        return body


class TrackBridgeTap(ModelTap):
    def static_response(self, positions_m, forces_down_N, sample_positions_m):
        rail = self._model.static_response(positions_m, forces_down_N, sample_positions_m)
        self._note("static response", force_positions_m=positions_m, forces_n=forces_down_N,
                   sample_positions_m=sample_positions_m, reply_rail_disp_m=rail)
        return rail

    def set_static_state(self, positions_m, forces_down_N, positions_next_m=None, forces_next_down_N=None,
                         delta_t=None):
        self._model.set_static_state(positions_m, forces_down_N, positions_next_m, forces_next_down_N, delta_t)
        self._note("set static", force_positions_m=positions_m, forces_n=forces_down_N,
                   force_positions_next_m=[] if positions_next_m is None else positions_next_m,
                   forces_next_n=[] if forces_next_down_N is None else forces_next_down_N,
                   delta_t_s=0.0 if delta_t is None else delta_t)

    def predict(self, step, dt, interface_dofs, interface_loads_N):
        disp = self._model.predict(step, dt, interface_dofs, interface_loads_N)
        self._note("predict", step, dt_s=dt, interface_dofs=interface_dofs, interface_loads_n=interface_loads_N,
                   reply_interface_disp_m=disp)
        return disp

    def sensor_readings(self, t_s=None):
        r = self._model.sensor_readings(t_s)
        self._note("sample", None, t_s, reply_station_acc_mps2=r["acc_mps2"], reply_station_disp_m=r["disp_m"],
                   reply_interface_forces_n=r["interface_forces_N"])
        return r


def _numbers(value):
    """A field's value as compared: a float, or a 1-D numpy array (indices as int64)."""
    if np.isscalar(value):
        return float(value)
    array = np.asarray(value)
    return array.astype(np.int64) if array.dtype.kind in "iu" else array.astype(np.float64).ravel()


# ---------------------------------------------------------------------------- the recorded side

def _sample_fields(node: str, reply) -> dict:
    if node == "vehicle":
        return {"reply_body_acc_mps2": reply.body_acc_mps2}
    return {"reply_station_acc_mps2": reply.station_acc_mps2, "reply_station_disp_m": reply.station_disp_m,
            "reply_interface_forces_n": reply.interface_forces_n}


def _loads(node: str, message, prefix: str = "") -> dict:
    if node == "vehicle":
        return {"wheel_forces_n": getattr(message, prefix + "wheel_forces_n")}
    return {"interface_dofs": getattr(message, prefix + "interface_dofs"),
            "interface_loads_n": getattr(message, prefix + "interface_loads_n")}


def recorded_events(node: str, calls) -> list:
    """The Events of one node's recorded calls (ttbi_record.exchange.Call), in the order the node
    handles them (module doc)."""
    events = []

    def note(kind, step=None, t_s=None, **values):
        events.append(Event(kind, step, t_s, {k: _numbers(v) for k, v in values.items()}))

    for call in calls:
        q, r = call.request, call.reply
        if r is None:
            raise ValueError(f"{node}: request {q.request_number} (step {q.step}, mode {q.mode}) has no recorded "
                             "reply: the bag is cut short")
        if q.mode == MODE_PREDICT:
            if q.commit_before:
                note("commit", q.step - 1, dt_s=q.commit_dt_s, **_loads(node, q, "commit_"))
            if q.publish_sample:
                note("sample", None, q.commit_t_s, **_sample_fields(node, r))
            reply = {"reply_wheel_disp_m": r.wheel_disp_m} if node == "vehicle" else \
                {"reply_interface_disp_m": r.interface_disp_m}
            note("predict", q.step, dt_s=q.dt_s, **_loads(node, q), **reply)
        elif q.mode == MODE_COMMIT:
            if q.step > 0:
                note("commit", q.step, dt_s=q.dt_s, **_loads(node, q))
            if q.publish_sample:
                note("sample", None, q.t_s, **_sample_fields(node, r))
        elif q.mode == MODE_STATIC and node == "vehicle":
            note("static loads", wheel_disp_m=q.wheel_disp_m, reply_wheel_forces_n=r.wheel_forces_n)
        elif q.mode == MODE_STATIC:
            note("static response", force_positions_m=q.force_positions_m, forces_n=q.forces_n,
                 sample_positions_m=q.sample_positions_m, reply_rail_disp_m=r.rail_disp_m)
        elif q.mode == MODE_SET_STATIC and node == "vehicle":
            note("set static", wheel_disp_m=q.wheel_disp_m, wheel_disp_next_m=q.wheel_disp_next_m,
                 delta_t_s=q.delta_t_s if q.wheel_disp_next_m.size else 0.0, reply_wheel_forces_n=r.wheel_forces_n)
        elif q.mode == MODE_SET_STATIC:
            moving = q.force_positions_next_m.size > 0
            note("set static", force_positions_m=q.force_positions_m, forces_n=q.forces_n,
                 force_positions_next_m=q.force_positions_next_m, forces_next_n=q.forces_next_n,
                 delta_t_s=q.delta_t_s if moving else 0.0)
        else:
            raise ValueError(f"{node}: request {q.request_number} has mode {q.mode}, which no step service has")
    return events


# ---------------------------------------------------------------------------- the comparison

@dataclass
class Difference:
    node: str
    index: int              # of the event in the node's list
    recorded: Event | None
    in_process: Event | None
    field: str | None
    text: str


def _field_difference(name: str, a, b) -> str | None:
    """What differs between a recorded and an in-process value (None: equal, bit for bit)."""
    if isinstance(a, float) or isinstance(b, float):
        return None if a == b else f"recorded {a!r}, in-process {b!r}"
    if a.shape != b.shape:
        return f"recorded {a.size} values, in-process {b.size}"
    unequal = np.flatnonzero(a != b)
    if not unequal.size:
        return None
    gaps = np.abs(a.astype(np.float64) - b.astype(np.float64))
    worst = int(np.argmax(gaps))
    return (f"{unequal.size} of {a.size} values differ; the largest |difference| {gaps[worst]:.6g} at index {worst} "
            f"(recorded {a[worst].item()!r}, in-process {b[worst].item()!r})")


def first_difference(node: str, recorded: list, in_process: list) -> Difference | None:
    """The first event where the two lists of Events differ (None: the same events, every number
    equal)."""
    for index, (a, b) in enumerate(zip(recorded, in_process)):
        if (a.kind, a.step) != (b.kind, b.step) or a.values.keys() != b.values.keys():
            return Difference(node, index, a, b, None, f"recorded {_name(a)}, in-process {_name(b)}")
        if a.t_s != b.t_s:
            return Difference(node, index, a, b, "t_s", f"{_name(a)}: recorded at t = {a.t_s!r} s, in-process "
                                                        f"at {b.t_s!r} s")
        for field, value in a.values.items():
            text = _field_difference(field, value, b.values[field])
            if text is not None:
                return Difference(node, index, a, b, field, f"{_name(a)}: {field}: {text}")
    if len(recorded) != len(in_process):
        n = min(len(recorded), len(in_process))
        longer = "recorded" if len(recorded) > n else "in-process"
        extra = (recorded if len(recorded) > n else in_process)[n]
        return Difference(node, n, recorded[n] if len(recorded) > n else None,
                          in_process[n] if len(in_process) > n else None, None,
                          f"the {longer} run goes on after event {n} ({_name(extra)}; "
                          f"{len(recorded)} recorded events, {len(in_process)} in-process)")
    return None


def _name(event: Event) -> str:
    if event.kind == "sample":
        return f"sample at t = {event.t_s:.6f} s"
    return event.kind if event.step is None else f"{event.kind} of step {event.step}"


def in_process_events(scenario: dict) -> dict:
    """{node: Events} of the in-process run of ``scenario`` on the coordinator's step path."""
    sim = build_simulation(scenario)
    taps = {"vehicle": VehicleTap(sim.vehicle, "vehicle"),
            "track_bridge": TrackBridgeTap(sim.track_bridge, "track_bridge")}
    sim.vehicle, sim.track_bridge = taps["vehicle"], taps["track_bridge"]
    sim.stm = sim.marching(STEP_SPLIT)
    run_simulation(sim, None, write_bag=False)
    return {node: tap.events for node, tap in taps.items()}


def compare(bag_path, scenario: dict) -> tuple:
    """({node: (recorded events, in-process events)}, [Difference]) of a bag's exchange against
    the in-process run of ``scenario``."""
    exchange = read_exchange(bag_path)
    ours = in_process_events(scenario)
    lists, differences = {}, []
    for node, side in exchange.items():
        recorded = recorded_events(node, side.calls)
        lists[node] = (recorded, ours[node])
        difference = first_difference(node, recorded, ours[node])
        if difference is not None:
            differences.append(difference)
    return lists, differences


def _scenario_of(bag_path, given: str | None) -> dict:
    """The scenario to run: ``given``, or the bag's (metadata custom_data), checked against the
    bag's SHA-256."""
    custom = ((open_bag(bag_path).metadata or {}).get("custom_data") or {})
    name = given if given is not None else custom.get("scenario")
    if not name:
        raise ScenarioError("--scenario", None, "the bag does not name its scenario: give it")
    scenario = load_scenario_file(resolve_scenario(name))
    wanted = custom.get("scenario_sha256")
    if wanted and scenario_hash(scenario) != wanted:
        raise ScenarioError("--scenario", name, f"its SHA-256 is {scenario_hash(scenario)[:12]}..., the bag's run "
                                                f"had {wanted[:12]}...: give the scenario the twin ran")
    return scenario


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ttbi_record.exchange_replay",
                                     description="Compare a recorded lockstep exchange with the in-process run.")
    parser.add_argument("bag", help="bag of a twin run with --record-exchange")
    parser.add_argument("--scenario", default=None, help="the run's scenario (default: the one the bag names)")
    args = parser.parse_args(argv)
    try:
        scenario = _scenario_of(args.bag, args.scenario)
        lists, differences = compare(args.bag, scenario)
    except (ScenarioError, BagReadError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"exchange of {args.bag} against the in-process run of {scenario.get('name', '')} (the coordinator's step "
          "path, this process's models):")
    for node, (recorded, ours) in lists.items():
        found = next((d for d in differences if d.node == node), None)
        verdict = "every event equal" if found is None else f"first difference at event {found.index}: {found.text}"
        print(f"  {node}: {len(recorded)} recorded events, {len(ours)} in-process; {verdict}")
    return 1 if differences else 0


if __name__ == "__main__":
    raise SystemExit(main())

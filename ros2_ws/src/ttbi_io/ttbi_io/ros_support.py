"""What every node of the twin shares: QoS, message fields, the scenario parameter, the handshake, main().

Imports rclpy (at import time); the physics modules never import this module.
"""

from __future__ import annotations

import array
import signal
import sys
import time

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.event_handler import PublisherEventCallbacks
from ttbi_common.scenario import ScenarioError, load_scenario_file, scenario_hash

from .constants import STEP_MODE_PING, sensor_qos, service_qos

# Sensor and result topics: reliable and transient-local, keep-last constants.SENSOR_QOS_DEPTH
# (about 2 s of the twin's densest output). Volatile subscribers match too (no history).
SENSOR_QOS = sensor_qos()


def create_sensor_publisher(node, msg_type, topic: str):
    """A publisher with SENSOR_QOS for a node of the lockstep loop, without QoS event handlers.

    rclpy gives every publisher default event handlers (incompatible QoS and type warnings),
    and the executor rebuilds its wait set with all of them before every callback: with the
    track-bridge node's dozen sensor topics that was ~0.8 ms per lockstep exchange (profile in
    BENCHMARKS.md). A mismatching subscriber still gets no data; only the warning is lost.
    """
    return node.create_publisher(msg_type, topic, SENSOR_QOS,
                                 event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))


# Lockstep services: reliable, one request at a time.
SERVICE_QOS = service_qos()


def float_array(values) -> array.array:
    """A float64[] message field from any sequence or numpy array.

    rosidl's generated setters check a list element by element (slow for the ~1000 samples of
    a detection zone); an array.array('d') is taken as it is.
    """
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def as_numpy(field) -> np.ndarray:
    """A float64[] message field (array.array or list) as a new numpy array."""
    if isinstance(field, array.array):
        return np.frombuffer(field, dtype=np.float64).copy()
    return np.asarray(field, dtype=np.float64)


def index_array(values) -> array.array:
    """A uint32[] message field (DOF indices) from any sequence or numpy array."""
    out = array.array("I")
    out.frombytes(np.ascontiguousarray(values, dtype=np.uint32).tobytes())
    return out


def as_indices(field) -> np.ndarray:
    """A uint32[] message field as a numpy array of int64 indices."""
    if isinstance(field, array.array):
        return np.frombuffer(field, dtype=np.uint32).astype(np.int64)
    return np.asarray(field, dtype=np.int64)


def load_node_scenario(node) -> tuple:
    """Declare and read the ``scenario`` parameter (a YAML file path): (scenario dict, sha256)."""
    node.declare_parameter("scenario", "")
    path = node.get_parameter("scenario").get_parameter_value().string_value
    if not path:
        raise ScenarioError("scenario", path, "set the ROS parameter: --ros-args -p scenario:=/path/to/scenario.yaml")
    scenario = load_scenario_file(path)
    return scenario, scenario_hash(scenario)


WARM_UP_STEPS_S = (5.0e-4, 5.0e-5)
"""Step sizes (s) of a node's throw-away steps. numba compiles a kernel for the types of its
arguments, not their values, so any step size runs the kernels the real steps run; the models'
factorisations for the run's own step sizes take milliseconds at the first call."""


def warm_up_kernels(node, run) -> float:
    """Load (or, with an empty cache, compile) the node's numba kernels and run them once:
    ``run()`` takes throw-away steps on a copy of the node's model. A node calls this before it
    offers its services, so that it answers the handshake only when its first step costs what
    every other step costs (the coordinator's call timeout is the same for all of them; a node
    that loaded its kernels inside the first call missed it on a busy machine). Logs and
    returns the time taken (s)."""
    t0 = time.monotonic()
    run()
    elapsed = time.monotonic() - t0
    node.get_logger().info(f"kernels loaded and run once ({elapsed:.1f} s)")
    return elapsed


def answer_handshake(node, scenario_sha256: str, request, response):
    """Accept a coordinator that runs the same scenario (same hash); refuse any other."""
    response.node = node.get_fully_qualified_name()
    response.scenario_sha256 = scenario_sha256
    response.accepted = request.scenario_sha256 == scenario_sha256
    if response.accepted:
        node.get_logger().info(f"coordinator {request.coordinator} connected (scenario {scenario_sha256[:12]})")
        response.error = ""
    else:
        response.error = (f"{response.node} runs scenario sha256 {scenario_sha256[:12]}..., the coordinator "
                          f"{request.coordinator} runs {request.scenario_sha256[:12]}...: start every node with "
                          "the same scenario file")
        node.get_logger().error(response.error)
    return response


def guarded_step(node, label: str, step, request, response):
    """Run ``step(request, response)``; any failure becomes ok = False with a message naming
    the node, the step and the mode, which the coordinator reports when it stops the run. The
    response carries the request's request_number; a ping (mode STEP_MODE_PING) is answered ok
    without a step."""
    response.request_number = request.request_number
    try:
        if request.mode != STEP_MODE_PING:
            step(request, response)
        response.ok = True
    except Exception as exc:
        response.ok = False
        response.error = f"{label} node, step {request.step}, mode {request.mode}: {exc}"
        node.get_logger().error(response.error)
    return response


def spin_node(make_node, args=None, spin=None) -> int:
    """Create a node and spin it (``spin(node)``, rclpy.spin when None) until Ctrl-C or SIGTERM;
    exit code 0 on a clean shutdown, 2 for a scenario error (printed), 1 for anything else."""
    # rclpy's handlers shut the context down on SIGINT and SIGTERM (spin then returns) and
    # chain to the handler installed before them: make that one a no-op for SIGTERM, so that
    # the process exits 0 after the clean shutdown instead of being killed by the default.
    signal.signal(signal.SIGTERM, lambda _signum, _frame: None)
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        (spin or rclpy.spin)(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except Exception:
        if rclpy.ok():
            raise
        # Ctrl-C or SIGTERM while the node was still making its entities (rclpy refuses them on
        # a context that is shut down): a clean shutdown as well.
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0

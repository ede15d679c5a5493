"""The floor of the separate layout: five processes exchanging the graph's messages in lockstep, doing
nothing else.

Run from the repository root (about a minute)::

    .venv/bin/python benchmarks/separate_floor.py                  # 10,800 steps, 3 runs
    .venv/bin/python benchmarks/separate_floor.py --no-recorder --work

Five processes (``sim``, ``ctl``, ``sup``, ``plan``, ``rec``) publish and subscribe the graph's seven
per-step topics with the contract's types and QoS (``ft_msgs_py.topics``), as the nodes do (docs/GRAPH.md):
22 deliveries a step. Each publishes pre-serialized bytes of the right size and joins its inputs by
count: ``ctl`` answers /joint_states k and desired k, ``sup`` /joint_states k, truth k and command k-1,
``plan`` /joint_states k (desired 0 first), and ``sim`` publishes step k+1 once it holds command k, mode
k and desired k+1. ``rec`` only counts. No decoding, no dynamics, no disk, no ``use_sim_time`` clocks;
each process spins rclpy's EventsExecutor in 10 ms slices, as the node loop does. ``--work`` adds a busy
wait where the graph's nodes compute (sim 50 us a step, ctl 20, sup 15, plan 22, rec 3 a message, about
what they take composed); ``--no-recorder`` leaves ``rec`` out (15 deliveries a step).

Prints the loop's wall time of each run (from the first step to the last answer, start-up excluded),
the simulator's CPU per step and the median time of one of its publish calls.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import sys
import time

ROLES = ("rec", "ctl", "sup", "plan", "sim")  # started in this order, the simulator last
WORK_S = {"sim": 50e-6, "ctl": 20e-6, "sup": 15e-6, "plan": 22e-6, "rec": 3e-6}


def _burn(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def run_role(role: str, steps: int, work: bool, recorder: bool) -> int:
    """One process of the floor; the simulator prints its result as one JSON line."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.experimental import EventsExecutor
    from rclpy.serialization import serialize_message
    from rclpy.task import Future
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from ft_msgs_py import topics as T

    types = {T.JOINT_STATES: JointState, T.FAULT_TRUTH: Float64MultiArray, T.CLOCK: Clock,
             T.EE_POSE: PoseStamped, T.COMMANDS: Float64MultiArray, T.SUPERVISOR_MODE: Float64MultiArray,
             T.DESIRED_STATE: Float64MultiArray}
    js = JointState(name=["phi1", "phi2", "phi3", "phi4"], position=[0.0] * 4, velocity=[0.0] * 4,
                    effort=[0.0] * 4)

    def array(n: int) -> bytes:
        return serialize_message(Float64MultiArray(data=[0.0] * n))

    data = {T.JOINT_STATES: serialize_message(js), T.FAULT_TRUTH: array(5), T.CLOCK: serialize_message(Clock()),
            T.EE_POSE: serialize_message(PoseStamped()), T.COMMANDS: array(4), T.SUPERVISOR_MODE: array(31),
            T.DESIRED_STATE: array(27)}
    publishes = {"sim": [T.JOINT_STATES, T.FAULT_TRUTH, T.CLOCK, T.EE_POSE], "ctl": [T.COMMANDS],
                 "sup": [T.SUPERVISOR_MODE], "plan": [T.DESIRED_STATE], "rec": []}
    subscribes = {"sim": [T.COMMANDS, T.SUPERVISOR_MODE, T.DESIRED_STATE],
                  "ctl": [T.JOINT_STATES, T.CLOCK, T.DESIRED_STATE, T.SUPERVISOR_MODE],
                  "sup": [T.JOINT_STATES, T.CLOCK, T.FAULT_TRUTH, T.COMMANDS],
                  "plan": [T.JOINT_STATES, T.CLOCK, T.SUPERVISOR_MODE],
                  "rec": list(types) if recorder else []}
    expected = {t: sum(t in subscribes[r] for r in ROLES) for t in types}
    cost = WORK_S[role] if work else 0.0

    rclpy.init()
    node = rclpy.create_node(f"floor_{role}")
    executor = EventsExecutor()
    executor.add_node(node)
    pubs = {t: node.create_publisher(types[t], t, T.TOPIC_BY_NAME[t].qos) for t in publishes[role]}
    got = dict.fromkeys(types, 0)
    done = [0]
    publish_s: list[float] = []

    def publish_step() -> None:
        for topic in publishes["sim"]:
            t0 = time.perf_counter()
            pubs[topic].publish(data[topic])
            publish_s.append(time.perf_counter() - t0)

    def react() -> None:
        k = done[0]
        if role == "ctl":
            while got[T.JOINT_STATES] > k and got[T.DESIRED_STATE] > k:
                _burn(cost)
                pubs[T.COMMANDS].publish(data[T.COMMANDS])
                k += 1
        elif role == "sup":
            while got[T.JOINT_STATES] > k and got[T.FAULT_TRUTH] > k and (k == 0 or got[T.COMMANDS] >= k):
                _burn(cost)
                pubs[T.SUPERVISOR_MODE].publish(data[T.SUPERVISOR_MODE])
                k += 1
        elif role == "plan":
            while got[T.JOINT_STATES] > k:
                _burn(cost)
                if k == 0:
                    pubs[T.DESIRED_STATE].publish(data[T.DESIRED_STATE])
                pubs[T.DESIRED_STATE].publish(data[T.DESIRED_STATE])
                k += 1
        elif role == "sim":
            while (k < steps and got[T.COMMANDS] > k and got[T.SUPERVISOR_MODE] > k
                   and got[T.DESIRED_STATE] > k + 1):
                k += 1
                _burn(cost)
                publish_step()
        done[0] = k

    def on_message(topic: str):  # noqa: ANN202
        def callback(_cdr: bytes) -> None:
            if role == "rec":
                _burn(cost)
            got[topic] += 1
            react()

        return callback

    for topic in subscribes[role]:
        node.create_subscription(types[topic], topic, on_message(topic), T.TOPIC_BY_NAME[topic].qos, raw=True)
    deadline = time.monotonic() + 60.0
    while (not all(p.get_subscription_count() >= expected[t] for t, p in pubs.items())
           and time.monotonic() < deadline):
        executor.spin_once(timeout_sec=0.05)
    if role == "sim":
        time.sleep(2.0)  # the others' subscriptions to each other match too
    cpu0 = resource.getrusage(resource.RUSAGE_SELF)
    t0 = time.perf_counter()
    if role == "sim":
        publish_step()

    def finished() -> bool:
        if role == "rec":
            return not recorder or (got[T.DESIRED_STATE] > steps and got[T.SUPERVISOR_MODE] >= steps)
        return done[0] >= steps

    end = time.monotonic() + 300.0
    while not finished() and time.monotonic() < end:
        executor.spin_until_future_complete(Future(), timeout_sec=0.01)
    wall = time.perf_counter() - t0
    cpu1 = resource.getrusage(resource.RUSAGE_SELF)
    if role == "sim":
        cpu = (cpu1.ru_utime + cpu1.ru_stime) - (cpu0.ru_utime + cpu0.ru_stime)
        print(json.dumps({"wall_s": wall, "steps": done[0], "sim_cpu_us_per_step": cpu / max(1, done[0]) * 1e6,
                          "publish_median_us": statistics.median(publish_s) * 1e6}), flush=True)
    time.sleep(0.5)  # the last samples reach their readers before the writers go
    executor.shutdown(timeout_sec=1.0)
    node.destroy_node()
    rclpy.shutdown()
    return 0 if finished() else 1


def run_once(steps: int, work: bool, recorder: bool) -> dict:
    """The five processes on a free domain; the simulator's result."""
    from ft_bringup import process_tools
    from ft_bringup.graph_runner import graph_domain

    flags = [*(["--work"] if work else []), *([] if recorder else ["--no-recorder"])]
    with graph_domain(None) as dom, process_tools.ProcessGroup(env=process_tools.graph_env(dom)) as group:
        for role in ROLES:
            if role == "rec" and not recorder:
                continue
            group.start(role, [sys.executable, os.path.abspath(__file__), "--role", role, "--steps", str(steps),
                               *flags])
        sim = group.procs["sim"]
        sim.popen.wait(timeout=400.0)
        time.sleep(1.0)
        group.stop_all()
        for line in sim.lines:
            if line.startswith("{"):
                return json.loads(line)
    raise RuntimeError(f"the floor's simulator gave no result: {sim.tail()}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=10800, help="lockstep steps (default %(default)s)")
    parser.add_argument("--repeat", type=int, default=3, help="runs (default %(default)s)")
    parser.add_argument("--work", action="store_true", help="busy-wait where the nodes compute")
    parser.add_argument("--no-recorder", dest="recorder", action="store_false", help="leave the recorder out")
    parser.add_argument("--role", choices=ROLES, help=argparse.SUPPRESS)  # a child process
    args = parser.parse_args(argv)
    if args.steps < 1 or args.repeat < 1:
        parser.error("--steps and --repeat must be >= 1")
    if args.role:
        return run_role(args.role, args.steps, args.work, args.recorder)
    print(f"separate-layout floor: {args.steps} steps, {'with' if args.recorder else 'without'} recorder, "
          f"{'with' if args.work else 'no'} busy work; {os.cpu_count()} CPUs, load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    walls = []
    for i in range(args.repeat):
        r = run_once(args.steps, args.work, args.recorder)
        walls.append(r["wall_s"])
        print(f"  run {i + 1}: {r['wall_s']:.3f} s ({r['wall_s'] / r['steps'] * 1e3:.3f} ms/step); simulator CPU "
              f"{r['sim_cpu_us_per_step']:.0f} us/step, publish median {r['publish_median_us']:.1f} us", flush=True)
    print(f"  median {statistics.median(walls):.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

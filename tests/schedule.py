"""The order the suite's tests are handed to pytest-xdist's workers in: the long ones first.

README's command, ``python -m pytest -n 2 --dist worksteal tests``, gives each worker a
contiguous share of the collected list (the first half to one, the second to the other) and lets
an idle worker steal the *tail* of the other's queue.  In the file order a 100 s test that comes
last runs alone at the end while the other core idles; and the three ``ars_lab_hard`` replays of
``tests/agents/test_shipped_models.py``, which fly the same stiffness-drift chain (146 segments
of perturbation maps, shared through the disk cache of :mod:`scole_gym.envs.library`), built it
twice when the two workers reached them at once.

:func:`order` puts the long tests at the heads of the shares (never stolen: a worker runs its
head itself), balanced between the shares by their measured durations (longest first, each to
the share with less work so far), and the rest of the tests after them in their collected order
(the tails that stealing balances).  The durations (:data:`DURATIONS`) are a run's
``--durations`` figures (docs/performance.md, "The test suite's time"); they only order the
tests and decide nothing else: a test not in the table counts as short, a renamed one just loses
its place at the front.  A module that has a module-scoped fixture moves as one block (its
fixture set up once per worker that runs it); the modules of :data:`SPLIT`, whose tests share
nothing but the disk cache, are ordered test by test.
"""

from __future__ import annotations

import os

__all__ = ["DURATIONS", "SPLIT", "durations_of", "order", "shares", "simulate"]

#: seconds per test (a node id, or its path and function without the parameters) in one run of
#: README's command on the 2-core machine under a load of 3-4 (tests/schedule.py: for the order
#: only).  The ``ars_lab_hard`` / ``ars_hard`` replays after the first of each plant read the
#: first's chain from the disk cache (a few seconds): they are listed at that cost so that they
#: run after it
DURATIONS = {
    "tests/test_sweep.py::test_interrupted_sweep_resumes_without_redoing_finished_trials": 101.4,
    "tests/test_sweep.py::test_two_trial_sweep_table_best_and_resume": 34.2,
    "tests/test_sweep.py::test_failing_trial_is_recorded_and_the_other_finishes": 23.3,
    "tests/test_sweep.py::test_uri_storage_sends_the_run_as_a_checkpoint": 11.4,
    "tests/test_docs_build.py::test_the_site_builds_without_warnings": 48.4,
    "tests/agents/test_shipped_models.py::test_shipped_model_repeats_its_recorded_episode[ars_lab_hard_s0-perturbed1e-12]": 61.0,
    "tests/agents/test_shipped_models.py::test_shipped_model_repeats_its_recorded_episode[ars_lab_hard_s0-nominal]": 37.6,
    "tests/agents/test_shipped_models.py::test_shipped_model_repeats_its_recorded_episode[ars_hard_s0-nominal]": 24.1,
    "tests/agents/test_shipped_models.py::test_shipped_model_repeats_its_recorded_episode[ars_hard_s0-perturbed1e-12]": 19.3,
    "tests/agents/test_shipped_models.py::test_shipped_model_repeats_its_recorded_episode[ars_medium_s0-nominal]": 15.1,
    "tests/agents/test_shipped_models.py::test_shipped_model_repeats_its_recorded_episode[ars_medium_s0-perturbed1e-12]": 13.2,
    "tests/agents/test_shipped_models.py::test_shipped_model_repeats_its_recorded_episode[ars_lab_residual_s0-nominal]": 4.7,
    "tests/envs/test_variants.py::test_a_small_variant_changes_every_baselines_flight_a_little[lab-nonlinear]": 51.1,
    "tests/envs/test_variants.py::test_a_small_variant_changes_every_baselines_flight_a_little[lab-perturbation]": 25.0,
    "tests/envs/test_variants.py::test_a_small_variant_changes_every_baselines_flight_a_little[orbit-nonlinear]": 24.8,
    "tests/envs/test_variants.py::test_a_small_variant_changes_every_baselines_flight_a_little[orbit-perturbation]": 4.9,
    "tests/envs/test_variants.py::test_the_lqr_family_survives_a_structure_known_to_10_percent[tracking-lqr-lab]": 39.3,
    "tests/envs/test_variants.py::test_the_lqr_family_survives_a_structure_known_to_10_percent[tracking-lqr-orbit]": 30.0,
    "tests/envs/test_variants.py::test_the_lqr_family_survives_a_structure_known_to_10_percent[lqr-orbit]": 13.4,
    "tests/envs/test_variants.py::test_the_lqr_family_survives_a_structure_known_to_10_percent[lqr-lab]": 9.3,
    "tests/baselines/test_time_optimal_maneuvers.py::test_time_optimal_and_tracking_lqr_settle_any_maneuver[yaw10-orbit-perturbation]": 32.9,
    "tests/baselines/test_time_optimal_maneuvers.py::test_time_optimal_and_tracking_lqr_settle_any_maneuver[roll-pitch35-lab-nonlinear]": 30.6,
    "tests/baselines/test_time_optimal_maneuvers.py::test_time_optimal_and_tracking_lqr_settle_any_maneuver[roll-pitch35-orbit-nonlinear]": 23.7,
    "tests/baselines/test_time_optimal_maneuvers.py::test_time_optimal_and_tracking_lqr_settle_any_maneuver[yaw10-orbit-nonlinear]": 22.4,
    "tests/baselines/test_time_optimal_maneuvers.py::test_time_optimal_and_tracking_lqr_settle_any_maneuver[yaw10-lab-nonlinear]": 15.2,
    "tests/baselines/test_time_optimal_maneuvers.py::test_time_optimal_and_tracking_lqr_settle_any_maneuver[roll-pitch35-lab-perturbation]": 9.8,
    "tests/baselines/test_time_optimal_maneuvers.py::test_time_optimal_and_tracking_lqr_settle_any_maneuver[roll-pitch35-orbit-perturbation]": 9.7,
    "tests/baselines/test_time_optimal_maneuvers.py::test_time_optimal_and_tracking_lqr_settle_untuned_axes[orbit-1-nonlinear]": 14.1,
    "tests/baselines/test_time_optimal_maneuvers.py::test_time_optimal_and_tracking_lqr_settle_untuned_axes[orbit-0-perturbation]": 11.2,
    "tests/baselines/test_time_optimal_maneuvers.py::test_time_optimal_and_tracking_lqr_settle_untuned_axes[orbit-0-nonlinear]": 8.0,
    "tests/baselines/test_time_optimal_maneuvers.py::test_time_optimal_and_tracking_lqr_settle_untuned_axes[orbit-1-perturbation]": 5.6,
    "tests/baselines/test_time_optimal_maneuvers.py::test_path_limit_keeps_the_lp_near_the_eigen_axis_path": 5.5,
    "tests/baselines/test_bounds.py::test_lab_pitch90_bound_is_found_below_an_infeasible_bang_bang_horizon": 34.7,
    "tests/baselines/test_bounds.py::test_time_optimal_relinearizes_a_large_slew_on_the_nonlinear_dynamics": 19.4,
    "tests/agents/test_student.py::test_the_clone_flies_its_training_maneuver_near_its_teacher": 17.2,
    "tests/agents/test_student.py::test_fine_tuning_starts_from_the_clones_weights": 15.7,
    "tests/agents/test_train.py::test_sigterm_saves_a_checkpoint": 14.6,
    "tests/envs/test_settling.py::test_lab_pitch90_env_settled_flag_agrees_with_the_evaluator": 12.0,
    "tests/agents/test_rl_zoo3.py::test_readme_rl_zoo3_command_runs_with_evaluation": 11.1,
    "tests/agents/test_rl_zoo3.py::test_rl_zoo3_trains_on_the_shipped_default_file": 7.3,
    "tests/agents/test_train_cli.py::test_budget_is_rounded_up_to_whole_rollouts_and_said_so": 11.1,
    "tests/physics/test_perturbation.py::test_discrete_step_equals_solve_ivp[lab-0.02]": 10.7,
    "tests/envs/test_nonlinear_batch.py::test_each_copy_flies_its_single_env_on_a_library_and_randomized_structures": 8.0,
    "tests/envs/test_challenge.py::test_every_tier_on_both_configs_passes_the_env_checkers": 7.7,
    "tests/agents/test_train_batched.py::test_batched_ppo_run_checkpoints_evaluates_resumes_and_loads": 5.8,
    "tests/baselines/test_distribution.py::test_baseline_flies_a_drawn_maneuver_in_a_vector_env": 5.0,
    "tests/baselines/test_distribution.py::test_baseline_flies_a_drawn_maneuver_as_the_fixed_one": 3.0,
    "tests/agents/test_distribution_agent.py::test_the_agent_carries_its_distribution_interface": 5.1,
    "tests/envs/test_perturbation_batch.py::test_batch_equals_the_single_envs_with_resets_at_different_steps": 3.0,
}
#: the modules whose tests share no module-scoped fixture: ordered test by test (the others move
#: as one block, so that a worker sets their module fixtures up once)
SPLIT = {
    "tests/agents/test_shipped_models.py", "tests/envs/test_variants.py", "tests/baselines/test_time_optimal_maneuvers.py",
    "tests/envs/test_settling.py", "tests/physics/test_perturbation.py", "tests/envs/test_nonlinear_batch.py",
    "tests/envs/test_challenge.py", "tests/baselines/test_distribution.py", "tests/envs/test_perturbation_batch.py",
    "tests/agents/test_train_batched.py",
}
#: a test at least this long (s) goes to a share's head
LONG_S = 3.0


def duration(nodeid):
    """The table's duration of ``nodeid`` (by its id, else by its path and function), else 0."""
    if nodeid in DURATIONS:
        return DURATIONS[nodeid]
    return DURATIONS.get(nodeid.split("[", 1)[0], 0.0)


def shares(n, n_workers):
    """The sizes of the contiguous shares pytest-xdist's worksteal scheduler hands ``n_workers``
    workers out of ``n`` tests (each ``remaining // workers_remaining``, the first first)."""
    out, left = [], n
    for i in range(n_workers):
        out.append(left // (n_workers - i))
        left -= out[-1]
    return out


def order(nodeids, n_workers):
    """The indices of ``nodeids`` (the collected order) in the order to run them in for
    ``n_workers`` workers (module docstring): a permutation of ``range(len(nodeids))``."""
    n = len(nodeids)
    if n_workers <= 1 or n == 0:
        return list(range(n))
    module = [nid.split("::", 1)[0] for nid in nodeids]
    long_modules = {m for i, m in enumerate(module) if duration(nodeids[i]) >= LONG_S}
    blocks, light = {}, []  # block key -> indices; the rest in their order
    for i, nid in enumerate(nodeids):
        m = module[i]
        if m in long_modules and m not in SPLIT:
            blocks.setdefault(m, []).append(i)
        elif duration(nid) >= LONG_S:
            blocks[nid] = [i]
        else:
            light.append(i)
    # longest first within a block (stable), blocks longest first, each to the least loaded share
    blocks = [sorted(b, key=lambda i: -duration(nodeids[i])) for b in blocks.values()]
    blocks.sort(key=lambda b: -sum(duration(nodeids[i]) for i in b))
    heads, load = [[] for _ in range(n_workers)], [0.0] * n_workers
    for b in blocks:
        w = min(range(n_workers), key=lambda j: (load[j], j))
        heads[w].extend(b)
        load[w] += sum(duration(nodeids[i]) for i in b)
    out, rest = [], iter(light)
    for size, head in zip(shares(n, n_workers), heads):
        out.extend(head)
        for _ in range(size - len(head)):
            i = next(rest, None)
            if i is None:
                break
            out.append(i)
    out.extend(rest)
    return out


def n_workers():
    """The number of pytest-xdist workers of this run (1 without xdist)."""
    try:
        return max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
    except ValueError:
        return 1


def simulate(nodeids, durations, n_workers=2):
    """The time (s) each of ``n_workers`` workers finishes at in a model of README's run: the
    workers take their contiguous shares of :func:`order`'s order (:func:`shares`), each runs its
    queue from the head, and a worker whose queue is empty takes the tail half of the longest
    other queue (pytest-xdist's worksteal, without its messages' latency), until nothing is left
    to take.  ``durations``: seconds by node id (a test not in it: 0).  Compares orders; the run
    itself is what to measure."""
    n = len(nodeids)
    perm = order(nodeids, n_workers)
    queues, start = [], 0
    for size in shares(n, n_workers):
        queues.append(perm[start:start + size])
        start += size
    clock, done = [0.0] * n_workers, [False] * n_workers
    while not all(done):
        w = min((j for j in range(n_workers) if not done[j]), key=lambda j: (clock[j], j))
        if not queues[w]:
            victim = max(range(n_workers), key=lambda j: len(queues[j]))
            take = len(queues[victim]) // 2
            if take == 0:
                done[w] = True
                continue
            queues[w], queues[victim] = queues[victim][-take:], queues[victim][:-take]
        clock[w] += durations.get(nodeids[queues[w].pop(0)], 0.0)
    return clock


def durations_of(text):
    """Seconds by node id (setup, call and teardown summed) from pytest's ``--durations`` lines in
    ``text`` (``12.34s call     tests/x.py::test_y``)."""
    import re

    out = {}
    for m in re.finditer(r"^([0-9.]+)s (?:call|setup|teardown)\s+(\S+)$", text, re.MULTILINE):
        out[m.group(2)] = out.get(m.group(2), 0.0) + float(m.group(1))
    return out


if __name__ == "__main__":  # python -m tests.schedule IDS DURATIONS: the simulated finish of each worker
    import sys

    ids = [line.strip() for line in open(sys.argv[1]) if "::" in line]
    times = durations_of(open(sys.argv[2]).read())
    ends = simulate(ids, times, 2)
    print(f"{len(ids)} tests, {sum(times.get(i, 0.0) for i in ids):.0f} s in all; the workers finish at "
          + ", ".join(f"{t:.0f}" for t in ends) + " s")

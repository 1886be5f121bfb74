"""The paper's bipedal task, in simulation (phases a-f of its task figure; ``footpad demo``).

Two twins (``sim://left``, ``sim://right`` through :func:`footpad.open`,
supervised), each with a scripted operator foot (:class:`footpad.sim.foot.Foot`
in ``track`` mode: the leg follows an intended pedal-tip trajectory through
a muscle impedance and yields to the rendered force); two torque-controlled
iiwas and a box in one pybullet world.  The feet perform:

====  =========  ==========================================================
a     idle       feet at rest, arms at their ready poses
b     fetch      the right arm reaches out and comes to the container's side
c     grasp      the left arm comes to the other side; both squeeze, then lift
d     load       hold while load is added to the box (two masses)
e     hammer     hold while the box is hammered (downward impulses)
f     retreat    lower the box, release, back to the ready poses
====  =========  ==========================================================

"Fetching" is the right arm's reach to the container: the arms have flat
pads, no gripper, so one arm alone cannot pick the box up; the bipedal grasp
squeezes the box between the two pads and friction holds it.

One job per module:

=========================================  =====================================================
:mod:`~footpad.teleop.task.config`         :class:`TaskConfig`, the phases (``PHASES``, ``PHASE_NAMES``)
:mod:`~footpad.teleop.task.scene`          :class:`TaskWorld`: table, box, both iiwas, load and hammer
:mod:`~footpad.teleop.task.operator`       the scripted operator: :class:`Script`, :func:`intent_scripts`, :class:`SoleHold`
:mod:`~footpad.teleop.task.metrics`        the paper's figures (``PAPER``), :class:`TaskMetrics`, :func:`compute_metrics`
:mod:`~footpad.teleop.task.log`            the per-cycle log and :class:`TaskResult` (``.npz`` / CSV format)
:mod:`~footpad.teleop.task.run`            :func:`run_task`: the headless run
:mod:`~footpad.teleop.task.plot`           :func:`plot_results`: the results figure
:mod:`~footpad.teleop.task.setup`          :func:`apply_setup`: a lab's setup file applied to the task (``demo --config``)
=========================================  =====================================================

Import the names from their modules (this package re-exports nothing).
"""

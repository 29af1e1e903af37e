"""Exo controllers: gait-phase estimation, phase-indexed impedance control, baselines,
safety and scores, as pure components that the closed-loop runner composes.

Modules: ``phase`` (+ ``mhe``) estimators; ``impedance`` controller; ``baselines`` zero
torque and spline profile; ``safety`` forecast / sensor / torque guards; ``metrics`` run
scores; ``base`` the shared ``ControllerInput``, ``TorqueLimits`` and ``Controller``
protocol. Signs: thigh angle and hip torque + = flexion; SI units inside, degrees only in
names that say so.
"""

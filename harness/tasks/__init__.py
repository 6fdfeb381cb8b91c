"""The contact tasks a cell can do, as data: load manipulation, snap-fit and drilling, one module
each, and the registry ``tasks()`` / ``task(name)`` that the commissioning and the benchmark ask
instead of comparing task names.

A task (harness.tasks.base.Task) says everything that differs between tasks: its program (the
robot's moves and the events that carry its force), the anomalies that can be injected into it,
how the detector sees its force by default (the direction and frame, the force mode, the tool
point) and the ``[task]`` fields of a scenario file it reads.

This package is a layer of its own, between sim and detect below and commission and benchmarks
above it: a task is both a program for the simulated robot (harness.sim) and the way the detector
takes its force (harness.detect's settings), and sim and detect know nothing of each other, so the
tasks cannot live in either; commission and benchmarks both build cells of these tasks, so the
tasks sit below them. They import from model, sim and the shared field reader only.
"""
from __future__ import annotations

from .base import Task
from .drilling import DRILLING
from .load_manipulation import LOAD_MANIPULATION
from .snap_fit import SNAP_FIT

# in the order the benchmark runs them (its run indices, and so its cycles, follow this order)
_TASKS = (LOAD_MANIPULATION, SNAP_FIT, DRILLING)


def tasks() -> tuple[Task, ...]:
    """Every task, in a fixed order."""
    return _TASKS


def task_names() -> tuple[str, ...]:
    """The names of every task (a scenario file's ``[task].kind``), in the order of tasks()."""
    return tuple(t.name for t in _TASKS)


def task(name: str) -> Task:
    """The task of this name; ValueError naming the tasks there are for another."""
    for t in _TASKS:
        if t.name == name:
            return t
    raise ValueError(f"unknown task {name!r}: one of {', '.join(task_names())}")


__all__ = ["Task", "task", "task_names", "tasks"]

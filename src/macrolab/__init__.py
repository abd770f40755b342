"""macrolab: macro-actions learnt from demonstration (PbD) and executed by reinforcement learning.

An implementation of Sung & Cho, "A Method for Learning Macro-Actions for Virtual Characters
Using Programming by Demonstration and Reinforcement Learning", as a declarative experiment
framework: components live in registries (:mod:`macrolab.registry`), experiments are Hydra
configs (``conf/``), runs are tracked in MLflow.
"""

from __future__ import annotations

__version__ = "0.1.0"

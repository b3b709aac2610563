"""Robot models: dynamics, state/input names, constraints."""

from oatrace.models._linear import LinearModel, Model, double_integrator

__all__ = ["LinearModel", "Model", "double_integrator"]

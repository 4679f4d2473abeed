"""The ANYmal-B-like robot: published figures, model description, batched leg kinematics."""

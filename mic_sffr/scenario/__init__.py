"""Scenario files: load, merge (extends), validate against scenarios/schema/keys.toml; the URDF import; planar kinematics."""

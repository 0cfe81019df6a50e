"""The base every package of the stack builds on: the error hierarchy, the checks of settings, the units.

It imports nothing of the project and nothing outside the standard library (not even numpy), so any
package, the robot description included, may use it; a contract in ``pyproject.toml`` keeps it so.
"""

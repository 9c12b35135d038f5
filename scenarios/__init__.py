"""Scenario files shipped with kegon; kegon-falls.yaml is the default scene."""

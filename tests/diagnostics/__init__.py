"""Tests of the diagnostics package."""

"""Tests of markerservo.batch (sweeps of simulated runs)."""

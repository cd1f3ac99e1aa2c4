"""Tests of markerservo.report."""

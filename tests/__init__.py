"""markerservo's tests, laid out like src/markerservo (see README.md)."""

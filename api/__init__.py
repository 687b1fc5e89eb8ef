"""The HTTP service: enrolment, tracking and live streaming over FastAPI."""

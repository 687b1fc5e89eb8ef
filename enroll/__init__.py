"""Enrolment: photos of a person and their height -> an identity profile."""

# here, where the CLI reads it without importing torch
MIN_PHOTOS = 3  # usable photos an enrolment needs by default

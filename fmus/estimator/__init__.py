"""The estimator FMU: continuous-discrete EKFs and the load's complementary filter."""

__all__ = []

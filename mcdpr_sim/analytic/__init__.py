"""The analytic model (paper §3-4): geometry and W, base statics, AWS and capacity margin,
ATS and twist margin, H-polytopes, the generic projection and named boundary exits."""

"""One router per resource: ``classify`` (/v1/classify), ``inference`` (the Open Inference Protocol's models and
infer), ``health`` (the OIP server metadata, liveness and readiness)."""

"""One router per resource: health, methods, maps, plan (synchronous), plans (jobs), scenarios (saved)."""

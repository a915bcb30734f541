"""The thesis Liquid State Machine in closed loop with a simulated arm (coming)."""

"""JSON, CSV and PNG reports of the stages (static state, Campbell diagram)."""

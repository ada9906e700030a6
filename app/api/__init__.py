"""The HTTP and WebSocket layer (FastAPI)."""

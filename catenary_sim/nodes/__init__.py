"""Node logic as plain classes driven by messages; the transport decides how the messages travel."""

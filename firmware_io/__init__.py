"""Serial guidance protocol: message table, framing, link supervision, device simulator, C decoder."""

"""Pure RSSI tools: the real Zumy dataset, window statistics and the trend classifier."""

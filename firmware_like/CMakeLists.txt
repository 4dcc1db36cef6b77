# firmware_like

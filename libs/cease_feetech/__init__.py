"""The Feetech STS serial-bus protocol: packets, the memory table, a bus client, and a bus emulator on a pty."""

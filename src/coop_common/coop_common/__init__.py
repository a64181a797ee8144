"""coop_common: the contract shared by every coop_annr node package (docs/architecture.md).

rclpy-free: `contract`, `defaults`, `exchange`, `spec`. Need rclpy / the message packages: `params`,
`messages`, `runtime`.
"""

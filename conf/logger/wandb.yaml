# wandb dashboards; mode offline (default) needs no network: `wandb sync outputs/.../wandb/...` later.
name: wandb
project: shepherd
mode: offline

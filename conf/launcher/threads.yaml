# launcher=threads (the default): each cell a thread of rl.suite running its commands, `jobs` at a time.
# Every launcher.* setting, its default and meaning: rl.config.LauncherConfig.
name: threads

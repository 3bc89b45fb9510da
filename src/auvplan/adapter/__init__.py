"""The mission adapter (deliberative layer): world model + mission -> MDP -> plan."""

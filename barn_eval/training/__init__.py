"""What the trainers of the learned planners share: training progress and the simulator as training sees it."""

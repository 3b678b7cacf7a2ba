"""The lift problem: tasks, the NLP and its solve, predictions, measures and gates, the battery."""

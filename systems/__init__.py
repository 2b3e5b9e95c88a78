"""Drake LeafSystems wrapping the FFSMS model: plants, controllers, planners, sources."""

"""Drake side of tpik-lab: plants, systems and diagrams of the missions."""

scan: {name: sun_mesh_phases, values: [0.1, 0.2]}

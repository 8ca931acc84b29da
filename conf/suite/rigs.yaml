# Other rigs: Shelf (5 cameras) and Campus (3 cameras), AP and PCP.
name: rigs
sets:
  shelf: {source: shelf, cameras: shelf}
  campus: {source: campus, cameras: campus}
pcp_sets: [shelf, campus]
tables:
  - title: Other rigs (Shelf, Campus)
    sets: [shelf, campus]
    metrics: [ap25, ap100, mpjpe, recall500, pcp]

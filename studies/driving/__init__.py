"""Paper 000, sections 3-5: two synthetic drivers, their cascade-network models
(``study=driving``, Table 2) and whether sigma picks the model that drives best
(``study=model_selection``). What both use: ``settings`` (the world and subjects),
``drives`` (the cached drives), ``models`` (training and choosing the models),
``symbols`` (the commands as symbols, the validating HMMs)."""

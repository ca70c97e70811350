"""Paper 000, sections 3-5: two synthetic drivers, their cascade-network models
(``study=driving``, Table 2) and whether sigma picks the model that drives best
(``study=model_selection``); ``data`` holds the drives and models both use."""

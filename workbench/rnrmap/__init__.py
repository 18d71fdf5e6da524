"""RNR-Map++: encoder, weighted registration (F_reg), map rotation and the map-conditioned renderer."""

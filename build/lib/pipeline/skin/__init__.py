"""The skin branch: depth segmentation, skin-colour thresholding, face removal, clustering."""

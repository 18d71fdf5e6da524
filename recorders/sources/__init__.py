"""Sources: each turns one kind of input (data set, bag, device) into session samples."""

"""SkelUnet dataset, training and evaluation."""

"""VLM models: video-text backbones (ViCLIP, CLIP, S3D, the synthetic instrument), frozen image encoders for pixel
observations, the tokenizer, checkpoint readers and the weights table. On `core` only."""

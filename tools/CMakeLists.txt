# tools: host-side programs and the code only they need (file importers, bakers).

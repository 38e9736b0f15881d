# tests for sim/ are added here

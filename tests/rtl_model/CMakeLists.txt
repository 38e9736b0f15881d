# tests for rtl_model/ are added here

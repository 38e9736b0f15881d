# host tests are added here
